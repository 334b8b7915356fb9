from objnav_jax.cli import main

raise SystemExit(main())
