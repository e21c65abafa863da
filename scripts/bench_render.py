#!/usr/bin/env python3
"""Rendering speed: `rowslam simulate --render` of a 10 m row at 10 Hz, all three
cameras at 640x480, organic preset at growth stage V12, JPEG/PNG encoding and
bag writing included; the whole command's wall time and the render+write time it
reports (`--json` bag.seconds), median of --repeat runs. The rover takes 33.3 s
to drive 10 m at 0.3 m/s: that is the real-time budget.
Usage: python3 scripts/bench_render.py [--repeat 3] [--preset organic] [--stage 12]
"""
import argparse, json, os, statistics, subprocess, tempfile, time

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--preset", default="organic")
    ap.add_argument("--stage", type=int, default=12)
    ap.add_argument("--length-m", default="10")
    ap.add_argument("--fps", default="10")
    ap.add_argument("--bin", default=None)
    a = ap.parse_args()
    binary = a.bin or subprocess.check_output([os.path.join(ROOT, "scripts/build.sh")], text=True).strip()
    tmp = tempfile.mkdtemp()
    walls, renders, summary = [], [], None
    for i in range(a.repeat):
        run = os.path.join(tmp, "run")
        # The row itself, no headlands: "a 10 m row".
        cmd = [binary, "simulate", "--preset", a.preset, "--seed", "1", "--length-m", a.length_m,
               "--set", "run.headland_m=0", "--set", "render.growth_stage=%d" % a.stage,
               "--render", "--fps", a.fps, "--force", "-o", run, "--json"]
        start = time.perf_counter()
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        walls.append(time.perf_counter() - start)
        r = json.loads(out)
        renders.append(r["bag"]["seconds"])
        summary = r["bag"]["summary"]
    drive = float(a.length_m) / 0.3
    print("%s, V%d, %s m at %s Hz: %d frames x 3 cameras, %d messages, %.1f MB; %d cores" % (
        a.preset, a.stage, a.length_m, a.fps, summary["frames"], summary["messages"],
        summary["bag_bytes"] / 1e6, os.cpu_count()))
    print("| | median s | runs | real-time budget s |")
    print("|---|---:|---|---:|")
    print("| render + encode + write | %.1f | %s | %.1f |" % (statistics.median(renders), ", ".join("%.1f" % t for t in renders), drive))
    print("| whole command | %.1f | %s | |" % (statistics.median(walls), ", ".join("%.1f" % t for t in walls)))


if __name__ == "__main__":
    main()
