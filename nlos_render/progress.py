"""Progress of long work, one way for every app: a tqdm bar when stderr is a terminal, else a
line on stderr at every 10% (count, rate, ETA) once the work has run for ``min_seconds``
(short work stays quiet), nothing with ``progress=false`` (the apps call :func:`configure`)."""

from __future__ import annotations

import sys
import time

_ENABLED = True


def configure(enabled: bool) -> None:
    """The default of every Progress made after this call (an app's ``progress`` key)."""
    global _ENABLED
    _ENABLED = bool(enabled)


class Progress:
    """``with Progress(n, "nlos-train: epoch 1/4", unit="batch") as p: p.update(1, loss=l)``"""

    def __init__(
        self,
        total: int,
        desc: str,
        enabled: bool | None = None,
        unit: str = "it",
        min_seconds: float = 1.0,
    ):
        self.total, self.desc, self.unit = max(int(total), 1), desc, unit
        self.enabled = _ENABLED if enabled is None else bool(enabled) and _ENABLED
        self.n, self.next_tenth, self.min_seconds = 0, 1, float(min_seconds)
        self.t0 = time.perf_counter()
        self.bar = None
        if self.enabled and sys.stderr.isatty():
            from tqdm import tqdm

            self.bar = tqdm(total=self.total, desc=desc, unit=unit, file=sys.stderr, leave=False)

    def update(self, k: int = 1, **postfix) -> None:
        self.n += k
        if not self.enabled:
            return
        if self.bar is not None:
            if postfix:
                self.bar.set_postfix(postfix, refresh=False)
            self.bar.update(k)
            return
        if self.n * 10 < self.next_tenth * self.total and self.n < self.total:
            return
        dt = time.perf_counter() - self.t0
        if dt < self.min_seconds:
            return
        self.next_tenth = self.n * 10 // self.total + 1
        rate = self.n / dt if dt > 0 else float("inf")
        eta = (self.total - self.n) / rate if rate > 0 else float("inf")
        extra = "".join(
            f", {k} {v:.4g}" if isinstance(v, float) else f", {k} {v}" for k, v in postfix.items()
        )
        print(
            f"{self.desc}: {self.n}/{self.total} ({100 * self.n / self.total:.0f}%), "
            f"{rate:.3g} {self.unit}/s, ETA {eta:.0f} s{extra}",
            file=sys.stderr,
            flush=True,
        )

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()
            self.bar = None

    def __enter__(self) -> Progress:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
