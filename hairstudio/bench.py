"""``hairstudio bench``: time every stage on the bundled sample, with peak memory.

Each stage's peak is the largest resident set size (RSS) of the process while the stage
ran (the kernel's high-water mark, see :class:`PeakMemory`); ``load`` is reading the
photos and the database and keying the pipeline; ``total`` is the whole run including
loading and writing.
``pause`` is the longest time between two progress reports of a stage: a cancel waits at
most that long. ``cpu`` is the process's CPU time (all threads) during the stage: on a busy
machine, ``cpu`` over the core count is what the stage would take with the cores to
itself. A node that runs beside the others on a worker thread (``photo_orientation``)
shows its own seconds only; the stages it ran beside carry its CPU time.
``--texture-sizes`` also times the texture synthesis alone at other texture sizes (the
``full`` preset otherwise).
"""

from __future__ import annotations

import os
import threading
import time
from pathlib import Path

from hairstudio.resources import sample_cameras
from hairstudio.stages.graph import GRAPH, STAGE_ORDER

#: Nodes that run on a worker thread beside the others: their seconds are not in the total.
BACKGROUND_NODES = tuple(name for name, (stage, _) in GRAPH.items() if stage.background)


class RssSampler:
    """Samples this process's resident set size in a background thread (the fallback of
    :class:`PeakMemory` where the kernel's high-water mark cannot be reset)."""

    def __init__(self, interval: float = 0.01):
        self.interval = interval
        self.peak = 0
        self._stop = threading.Event()
        self._page = os.sysconf("SC_PAGE_SIZE")
        self._thread = threading.Thread(target=self._loop, daemon=True)

    def rss(self) -> int:
        with open("/proc/self/statm") as statm:
            return int(statm.read().split()[1]) * self._page

    def _loop(self):
        while not self._stop.is_set():
            self.peak = max(self.peak, self.rss())
            time.sleep(self.interval)

    def reset(self) -> None:
        self.peak = self.rss()

    def __enter__(self):
        self.reset()
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()


class PeakMemory:
    """Peak resident set size since the last :meth:`reset`, bytes.

    Linux keeps the high-water mark itself (``VmHWM``) and resets it when ``5`` is written
    to ``/proc/self/clear_refs``: exact, and free, where a sampling thread every 10 ms
    missed short peaks and took about 3 % of a core from the stages it measured. Where that
    file cannot be written, :class:`RssSampler` samples instead.
    """

    def __init__(self):
        self._sampler = None if self._reset_mark() else RssSampler()

    @staticmethod
    def _reset_mark() -> bool:
        try:
            with open("/proc/self/clear_refs", "w") as clear_refs:
                clear_refs.write("5")
            return True
        except OSError:
            return False

    @staticmethod
    def _mark() -> int:
        with open("/proc/self/status") as status:
            for line in status:
                if line.startswith("VmHWM:"):
                    return int(line.split()[1]) * 1024
        return 0

    def reset(self) -> None:
        if self._sampler is None:
            self._reset_mark()
        else:
            self._sampler.reset()

    @property
    def peak(self) -> int:
        if self._sampler is None:
            return self._mark()
        return max(self._sampler.peak, self._sampler.rss())

    def __enter__(self):
        if self._sampler is not None:
            self._sampler.__enter__()
        self.reset()
        return self

    def __exit__(self, *exc):
        if self._sampler is not None:
            self._sampler.__exit__(*exc)


def bench_preset(preset: str, out_dir: Path) -> dict:
    """Run the sample at ``preset``; returns seconds and peak RSS (bytes) per stage."""
    from hairstudio.reconstruction import (load_database, load_inputs, make_report, run_pipeline,
                                           write_outputs)
    from hairstudio.stages.graph import build_pipeline

    peaks: dict[str, int] = {}
    pauses: dict[str, float] = {}
    cpu: dict[str, float] = {}
    with PeakMemory() as memory:
        started = time.perf_counter()
        capture, head = load_inputs(sample_cameras())
        database = load_database("database")
        pipeline = build_pipeline(capture, head, preset, database=database)
        load_seconds = time.perf_counter() - started
        current = {"node": None, "at": time.perf_counter(), "cpu": time.process_time()}

        def on_event(event):
            now = time.perf_counter()
            if event.node != current["node"]:
                current["node"] = event.node
                current["cpu"] = time.process_time()
                memory.reset()
            else:
                pauses[event.node] = max(pauses.get(event.node, 0.0), now - current["at"])
            current["at"] = now
            if event.seconds is not None:
                peaks[event.node] = memory.peak
                cpu[event.node] = time.process_time() - current["cpu"]

        reconstruction = run_pipeline(pipeline, on_event)
        write_started, write_cpu = time.perf_counter(), time.process_time()
        memory.reset()
        report = write_outputs(out_dir, reconstruction, capture, head,
                               lambda: make_report(reconstruction, capture, head, preset,
                                                   time.perf_counter() - started, {}))
        peaks["export"] = memory.peak
        seconds = dict(reconstruction.seconds)
        seconds["load"] = load_seconds
        seconds["export"] = time.perf_counter() - write_started
        cpu["export"] = time.process_time() - write_cpu
        seconds["total"] = time.perf_counter() - started
        peaks["total"] = max(peaks.values())
    texture = reconstruction.results["synthesize"]
    return {"seconds": seconds, "peak": peaks, "pause": pauses, "cpu": cpu, "report": report,
            "synthesis": dict(getattr(texture, "seconds", {}))}


def format_table(runs: dict) -> str:
    """A Markdown table of seconds and peak RSS per stage for each preset."""
    presets = list(runs)
    header = "| stage | " + " | ".join(f"{p} s | {p} cpu s | {p} peak MiB | {p} pause s"
                                       for p in presets) + " |"
    rule = "| --- | " + " | ".join("---: | ---: | ---: | ---:" for _ in presets) + " |"
    lines = [header, rule]
    for stage in ("load",) + STAGE_ORDER + ("export", "total"):
        cells = []
        beside = stage in BACKGROUND_NODES
        for preset in presets:
            seconds = runs[preset]["seconds"].get(stage)
            # A background node's CPU, memory and pauses are the other stages' too.
            peak = None if beside else runs[preset]["peak"].get(stage)
            pause = None if beside else runs[preset].get("pause", {}).get(stage)
            cpu = None if beside else runs[preset].get("cpu", {}).get(stage)
            cells.append(f"{seconds:.2f}" if seconds is not None else "")
            cells.append(f"{cpu:.1f}" if cpu is not None else "")
            cells.append(f"{peak / 2**20:.0f}" if peak is not None else "")
            cells.append(f"{pause:.2f}" if pause is not None else "")
        label = f"{stage} (beside the others)" if beside else stage
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def bench_texture_sizes(sizes) -> list[dict]:
    """Time ``synthesize`` alone on the sample at ``full`` with other texture sizes.

    Returns
    -------
    list of dict
        Per size: ``size``, ``seconds``, ``peak`` (bytes, RSS during the stage), ``pause``
        (longest time between two progress reports) and ``texels`` (valid, finest scale).
    """
    from hairstudio.core.pipeline import drain
    from hairstudio.reconstruction import load_database, load_inputs
    from hairstudio.stages.graph import build_pipeline

    capture, head = load_inputs(sample_cameras())
    database = load_database("database")
    rows = []
    for size in sizes:
        pipeline = build_pipeline(capture, head, "full", {"remesh": {"texture_size": int(size)}},
                                  database=database)
        upstream = drain(pipeline.run("remesh"))
        with PeakMemory() as memory:
            started = last = time.perf_counter()
            pause = 0.0
            for event in pipeline.run("synthesize"):
                now = time.perf_counter()
                pause, last = max(pause, now - last), now
            rows.append({"size": int(size), "seconds": time.perf_counter() - started,
                         "peak": memory.peak, "pause": pause,
                         "texels": int(upstream["remesh"].valid.sum())})
    return rows


def format_synthesis(runs: dict, sizes: list) -> str:
    """Where the synthesis's time goes per preset, and how it scales with texture size."""
    lines = []
    for preset, run in runs.items():
        phases = {k[len("phase "):]: v for k, v in run.get("synthesis", {}).items()
                  if k.startswith("phase ")}
        if phases:
            lines.append(f"synthesis at {preset}: " + ", ".join(
                f"{name} {seconds:.2f} s" for name, seconds in phases.items()))
    if sizes:
        lines += ["", "| texture | texels | synthesize s | peak MiB | pause s |",
                  "| ---: | ---: | ---: | ---: | ---: |"]
        lines += [f"| {row['size']} | {row['texels']} | {row['seconds']:.2f} | "
                  f"{row['peak'] / 2**20:.0f} | {row['pause']:.2f} |" for row in sizes]
    return "\n".join(lines)


def run_benchmark(presets, output, texture_sizes=()) -> int:
    """Time ``new`` on four 12-megapixel photos, then run the presets in order; print the
    table and each run's mask IoU."""
    from hairstudio.photos.benchmark import bench_new_project

    new = bench_new_project(Path(output) / "new")
    print(f"new: four {new['megapixels']:.0f}-megapixel photos in {new['seconds']:.1f} s "
          f"(views {', '.join(new['views'])})")
    runs = {}
    for preset in presets:
        runs[preset] = bench_preset(preset, Path(output) / preset)
    sizes = bench_texture_sizes(texture_sizes) if texture_sizes else []
    if runs:
        print(format_table(runs))
    for preset, run in runs.items():
        report = run["report"]
        ious = ", ".join(f"{name} {view['iou']:.3f}" for name, view in report["views"].items())
        print(f"{preset}: {report['strands']} strands, {report['points']} points; mask IoU {ious}")
    synthesis = format_synthesis(runs, sizes)
    if synthesis:
        print(synthesis)
    return 0


def bench_batch(out_dir, subjects: int = 4, workers=(1, 2), preset: str = "preview") -> list[dict]:
    """Throughput of ``hairstudio batch`` on a LocalCluster with each worker count.

    The subjects are the bundled sample with different seeds; each worker count runs into a
    fresh folder (nothing skipped), back to back.

    Returns
    -------
    list of dict
        Per worker count: ``workers``, ``subjects`` (done), ``seconds`` (wall, cluster start
        included), ``per_minute`` (subjects per minute), ``task_seconds`` (mean time of
        one subject inside its worker), ``task_cpu`` (mean CPU seconds of one subject in its
        worker process; the first subject of each worker also loads the libraries and the
        compiled kernels), ``busy_cores`` (the subjects' CPU seconds over the wall time: how
        many cores the batch kept busy) and ``load`` (the machine's 1-minute load average,
        mean of before and after: other processes' work inflates the times).
    """
    import shutil

    from hairstudio.batch.run import run_batch
    from hairstudio.resources import sample_dir

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    manifest = out_dir / "subjects.csv"
    rows = [f"sample-{seed},{sample_dir() / 'cameras.json'},{seed}" for seed in range(subjects)]
    manifest.write_text("subject,cameras,seed\n" + "\n".join(rows) + "\n", encoding="utf-8")
    results = []
    for count in workers:
        target = out_dir / f"workers-{count}"
        shutil.rmtree(target, ignore_errors=True)
        load_before = os.getloadavg()[0]
        started = time.perf_counter()
        document = run_batch(manifest, target, preset=preset, workers=count, progress=False)
        seconds = time.perf_counter() - started
        load = (load_before + os.getloadavg()[0]) / 2
        done = [row for row in document["subjects"] if row["status"] == "done"]
        cpu = sum(r.get("cpu_seconds", 0.0) for r in done)
        results.append({"workers": count, "subjects": len(done), "seconds": seconds,
                        "per_minute": 60.0 * len(done) / seconds,
                        "task_seconds": sum(r["seconds"] for r in done) / max(len(done), 1),
                        "task_cpu": cpu / max(len(done), 1), "busy_cores": cpu / seconds,
                        "load": load})
    return results


def format_batch(results: list[dict]) -> str:
    """A Markdown table of :func:`bench_batch`'s results, with the speed-up over the first."""
    lines = ["| workers | subjects | wall s | subjects / min | s per subject in a worker | "
             "CPU s per subject | cores busy | speed-up | load |",
             "| ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: | ---: |"]
    base = results[0]["per_minute"] if results else 1.0
    lines += [f"| {r['workers']} | {r['subjects']} | {r['seconds']:.1f} | {r['per_minute']:.2f} | "
              f"{r['task_seconds']:.1f} | {r['task_cpu']:.1f} | {r['busy_cores']:.2f} | "
              f"{r['per_minute'] / base:.2f}x | {r['load']:.1f} |"
              for r in results]
    return "\n".join(lines)
