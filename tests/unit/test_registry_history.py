"""JobRun bookkeeping without a database write path: loss-history thinning, ETA, NaN."""

from __future__ import annotations

from app.worker.handlers import JobRun


class _NoWrite(JobRun):
    def flush(self) -> None:  # the real flush writes to the job row; here we only inspect
        self._dirty = False


def _run(**kw) -> JobRun:
    return _NoWrite(job_id=1, kind="retrain", config={}, operator_id=None, ctx=None,
                    worker_id="h:1", min_write_s=1e9, **kw)


def test_history_keeps_at_most_max_points_evenly_spaced():
    run = _run(max_history=100)
    for e in range(1, 2001):
        run.progress(stage="cfm", epoch=e, epochs=2000, train_loss=1.0 / e)
    hist = run.loss_history
    epochs = [p["epoch"] for p in hist]
    assert len(hist) <= 101 and epochs[0] == 1 and epochs[-1] == 2000
    steps = {b - a for a, b in zip(epochs[1:-1], epochs[2:-1], strict=False)}
    assert steps == {20}  # ceil(2000 / 100)


def test_unknown_epoch_count_doubles_the_stride():
    run = _run(max_history=50)
    for e in range(1, 501):
        run.progress(stage="ae", epoch=e, train_loss=float(e))
    hist = run.loss_history
    assert len(hist) <= 52 and hist[0]["epoch"] == 1


def test_eta_and_nan_are_sanitised():
    run = _run()
    run.progress(stage="encode", epoch=1, epochs=1, train_loss=float("nan"), val_loss=None)
    assert run.last_progress["train_loss"] is None
    assert run.loss_history == []  # no finite loss: nothing to plot
    run.progress(stage="cfm", epoch=10, epochs=100, train_loss=0.5)
    assert run.last_progress["eta_s"] >= 0 and run.last_progress["stage"] == "cfm"
    run.progress(stage="cfm", epoch=10, epochs=100, train_loss=0.5, eta_s=12.0)
    assert run.last_progress["eta_s"] == 12.0
