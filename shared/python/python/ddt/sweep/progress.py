"""Progress over a sweep's cells: a bar on a terminal, a line per cell otherwise, JSON lines
(``--progress json``) or nothing."""
import json
import sys
import time


class Progress:
    def __init__(self, total, mode="auto", out=sys.stderr):
        self.total, self.done, self.failed, self.out = total, 0, 0, out
        self.mode = ("bar" if out.isatty() else "lines") if mode == "auto" else mode
        self.t0 = time.time()

    def note(self, text):
        if self.mode in ("bar", "lines"):
            print(("\r\x1b[2K" if self.mode == "bar" else "") + text, file=self.out, flush=True)
            self._bar()
        elif self.mode == "json":
            print(json.dumps({"note": text}), file=self.out, flush=True)

    def cell(self, cell, outcome, error=None):
        self.done += 1
        self.failed += error is not None
        elapsed = time.time() - self.t0
        if self.mode == "json":
            print(json.dumps({"cell": cell.key, "params": cell.params, "status": "failed" if error else outcome["status"],
                              "seconds": None if error else round(outcome["seconds"], 3), "done": self.done,
                              "total": self.total, "elapsed": round(elapsed, 1),
                              **({"error": str(error)} if error else {})}), file=self.out, flush=True)
        elif self.mode == "lines":
            what = f"FAILED: {error}" if error else f"{outcome['status']} ({outcome['seconds']:.1f} s)"
            print(f"[{self.done}/{self.total}, {elapsed:.0f} s] {cell.label()}: {what}", file=self.out, flush=True)
        elif self.mode == "bar":
            if error:
                print(f"\r\x1b[2K{cell.label()}: FAILED: {error}", file=self.out, flush=True)
            self._bar()

    def _bar(self):
        if self.mode != "bar":
            return
        width = 30
        filled = width * self.done // max(self.total, 1)
        elapsed = time.time() - self.t0
        eta = elapsed / self.done * (self.total - self.done) if self.done else 0
        print(f"\r[{'#' * filled}{'.' * (width - filled)}] {self.done}/{self.total} cells, {elapsed:.0f} s"
              f"{f', about {eta:.0f} s left' if self.done else ''}{f', {self.failed} failed' if self.failed else ''}",
              end="", file=self.out, flush=True)

    def close(self):
        if self.mode == "bar":
            print(file=self.out, flush=True)
