"""How long an embedding call waits in one ModelServer while the VLM is busy (sleep VLM):
4 callers caption without pause (a VLM batch is always running), 4 others embed one new text every 50 ms; prints their embed calls' latency. Usage: python scripts/bench_embed_wait.py [TIME_SCALE]"""
import itertools, json, sys, threading, time
import numpy as np
from objnav_jax.config import load_config
from objnav_jax.models import FrameSet, build_models, load_prompts
from objnav_jax.models.sleep_vlm import SleepVlm

scale = float(sys.argv[1]) if len(sys.argv) > 1 else 0.25
cfg = load_config(None, ["vlm.max_wait_ms=5", "vlm.cache_dir=none"])
server = build_models(cfg, vlm=SleepVlm(64, scale))
server.embed(["warm up"])
prompt = load_prompts().caption
fs = FrameSet(np.zeros((5, 48, 64, 3), np.uint8))
stop = threading.Event(); lat = []; n = itertools.count()
def captioner():
    while not stop.is_set():
        server.caption([fs], prompt)
def embedder():
    while not stop.is_set():
        t = time.perf_counter(); server.embed([f"a new caption {next(n)}"]); lat.append(time.perf_counter() - t)
        time.sleep(0.05)
threads = [threading.Thread(target=captioner) for _ in range(4)] + [threading.Thread(target=embedder) for _ in range(4)]
[t.start() for t in threads]; time.sleep(12); stop.set(); [t.join() for t in threads]
st = server.stats(); server.close()
print(json.dumps({"time_scale": scale, "embed_calls": len(lat), "embed_call_ms_mean": round(1000 * float(np.mean(lat)), 1),
                  "embed_call_ms_p95": round(1000 * float(np.percentile(lat, 95)), 1),
                  "embed_model_ms_per_batch": round(1000 * st["embed"]["model_time_s"] / max(1, st["embed"]["batches"]), 1),
                  "caption_batch_s": round(st["caption"]["model_time_s"] / max(1, st["caption"]["batches"]), 3)}))
