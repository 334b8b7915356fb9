# T_target of MP3D's goal categories beyond the sixteen (objnav_jax.categories.EXTRA_CATEGORIES),
# hand-written as target_descriptions.yaml's are. A separate file: a vlm.target_descriptions_file
# needs only the sixteen, and these fill in the categories it does not give.
picture: >-
  A picture is usually found hanging on a wall, above a sofa, a bed, a fireplace or a sideboard,
  in a living room, a bedroom, a hallway or a dining room.
cushion: >-
  A cushion is usually found on a sofa, an armchair or a bed, or on the floor of a living room
  or a bedroom, near a coffee table, a rug or a window seat.
chest_of_drawers: >-
  A chest of drawers is usually found against a wall in a bedroom, near a bed, a wardrobe or a
  mirror, sometimes in a hallway, with a lamp or small objects on top.
stool: >-
  A stool is usually found at a kitchen counter or an island, at a bar, beside a vanity in a
  bathroom or a bedroom, or in a workshop or a utility room.
towel: >-
  A towel is usually found in a bathroom, hanging on a rail or a hook near a sink, a shower or a
  bathtub, or folded on a shelf or in a cabinet.
shower: >-
  A shower is usually found in a bathroom, behind a glass door or a curtain, near a bathtub, a
  toilet, a sink and towels on a rail.
fireplace: >-
  A fireplace is usually found against a wall of a living room, facing a sofa and armchairs,
  with a mantel, pictures or a mirror above it and a rug in front.
gym_equipment: >-
  Gym equipment is usually found in a home gym, a basement, a garage or a spare room, with
  mats, weights, a mirror and a treadmill or an exercise bike.
seating: >-
  Seating such as a bench or an ottoman is usually found in a living room, a hallway, at the
  foot of a bed or by a window, near a table, a sofa or a wall.
clothes: >-
  Clothes are usually found in a bedroom or a walk-in closet, in a wardrobe, on a chair or a bed,
  in a laundry room near a washing machine, or on hooks in a hallway.
