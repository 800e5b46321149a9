"""Operator-station latencies, server side (issue 7 budgets).

* capture → scene sent: the Capture action of one tab (camera + proposer + cloud + all
  scene messages flushed to the websocket) — budget ≤ 1.5 s;
  reference: the bare ``capture_frame`` + ``propose_for_frame`` compute.
* selection → preview message: selecting a proposal (offsets reset, CFM preview when a
  model is active, gizmo + meshes + panel updates sent) — budget ≤ 50 ms;
  reference: ``registry.preview`` alone (or, without a model, one mesh message).
* slider change → gizmo update: one depth-slider event (clip, gizmo pose and read-out
  sent) — budget ≤ 30 ms; reference: one bare ``gizmo.position`` assignment.

A real ``viser.ViserServer`` and a real websocket client (the viser protocol, messages
drained in a thread) stand in for the browser, so what is timed is exactly the server's
work. Usage: ``python benchmarks/operator.py [--data-dir DIR] [--repeats N]``; with a
data dir that has an active model, or with ``--tiny-model``, the CFM preview is timed too.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

import numpy as np  # noqa: E402


def _pct(values: list[float], q: float) -> float:
    return float(np.percentile(np.asarray(values), q))


def _report(name: str, values: list[float], ref: list[float], budget_ms: float) -> None:
    med, p95 = statistics.median(values), _pct(values, 95)
    rmed = statistics.median(ref) if ref else float("nan")
    ok = "OK" if p95 <= budget_ms else "OVER"
    print(f"{name:<32} median {med:8.2f} ms  p95 {p95:8.2f} ms  budget {budget_ms:7.1f} ms  "
          f"{ok:<4}  ref median {rmed:8.2f} ms  ratio {med / rmed if rmed else float('nan'):6.2f}")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data-dir", type=Path, default=None)
    ap.add_argument("--repeats", type=int, default=5, help="captures (each 20 selections)")
    ap.add_argument("--tiny-model", action="store_true",
                    help="train a tiny AE + CFM on the benchmark's own pairs (≈ 20 s) so the "
                         "preview path is timed with a real model")
    args = ap.parse_args(argv)

    import torch

    torch.set_num_threads(1)
    import viser

    from app.auth import create_operator
    from app.config import load_settings
    from app.context import build_context
    from app.operator.station import OperatorStation
    from collector.camera import capture_frame
    from collector.grasping import propose_for_frame
    from tests.integration.operator_helpers import ProtocolClient

    data_dir = args.data_dir or Path(tempfile.mkdtemp(prefix="softgrasp-bench-"))
    settings = load_settings(data_dir=data_dir, robot="record")
    ctx = build_context(settings)
    with ctx.transaction() as s:
        _, token = create_operator(s, f"bench{int(time.time() * 1000) % 10**9}", "operator")
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    station = OperatorStation(server, ctx, poll_s=0).attach()
    client = ProtocolClient(server.get_port())
    try:
        deadline = time.monotonic() + 20
        while not station.views and time.monotonic() < deadline:
            time.sleep(0.02)
        view = next(iter(station.views.values()))
        if not view.try_login(token, remember=False):
            raise SystemExit("login failed")
        has_model = station.registry is not None and station.registry.active() is not None
        print(f"viser {viser.__version__}; model active: {has_model}; data dir {data_dir}")

        objects = ["005_tomato_soup_can", "003_cracker_box", "025_mug", "013_apple",
                   "006_mustard_bottle"]
        cap_ms, cap_ref, sel_ms, sel_ref, sld_ms, sld_ref = [], [], [], [], [], []
        giz_ms: list[float] = []
        captures = []
        view.capture_panel.object.value = objects[0]  # warm-up (imports, mesh caches)
        view.capture_panel.seed.value = 99
        view.do_capture()
        for k in range(args.repeats):
            name = objects[k % len(objects)]
            view.capture_panel.object.value = name
            view.capture_panel.seed.value = 100 + k
            t0 = time.perf_counter()
            view.do_capture()
            view.client.flush()
            cap_ms.append((time.perf_counter() - t0) * 1000)
            t0 = time.perf_counter()  # the reference runs second: same (warm) caches
            frame = capture_frame(settings, object_name=name, seed=100 + k)
            propose_for_frame(frame, top=20)
            cap_ref.append((time.perf_counter() - t0) * 1000)
            captures.append(view.session.capture)
            for i in range(min(4, len(view.session.proposals))):  # pairs for --tiny-model
                view.session.select(i)
                view.session.set_field("depth", 0.005 * (i + 1))
                view.session.save()
        if args.tiny_model and not has_model:
            from tests.integration.worker_helpers import register_tiny_models

            register_tiny_models(ctx, n=1, cfm_epochs=10)
            station.registry.invalidate()
            has_model = station.registry.active() is not None
            print(f"trained a tiny model on {len(captures) * 4} pairs; active: {has_model}")
        for cap in captures:
            view.session.current.set(view.session.operator.id, cap.id)
            view.session.resume()
            view.render_capture()
            n = len(view.session.proposals)
            for i in range(min(n, 20)):
                t0 = time.perf_counter()
                view.do_select(i)
                view.client.flush()
                sel_ms.append((time.perf_counter() - t0) * 1000)
                giz_ms.append(view.timings["render_selection"])
                t0 = time.perf_counter()
                if has_model:
                    station.registry.preview(cap, view.session.rigid_pose.to_list())
                else:
                    view.scene.gizmo.position = (0.001 * i, 0.0, 0.0)
                sel_ref.append((time.perf_counter() - t0) * 1000)
            for j in range(40):
                value = 0.0005 * (j % 80)
                t0 = time.perf_counter()
                view.do_slider("depth", value)
                view.client.flush()
                sld_ms.append((time.perf_counter() - t0) * 1000)
                t0 = time.perf_counter()
                view.scene.gizmo.position = (value, 0.0, 0.0)
                view.client.flush()
                sld_ref.append((time.perf_counter() - t0) * 1000)
        _report("capture -> scene sent", cap_ms, cap_ref, 1500.0)
        over = [a - b for a, b in zip(cap_ms, cap_ref, strict=True)]
        print(f"  station overhead of a capture (total − camera+proposer reference): median "
              f"{statistics.median(over):.0f} ms")
        _report("selection -> preview sent" + (" (CFM)" if has_model else " (no model)"),
                sel_ms, sel_ref, 50.0)
        print(f"  of which selection -> gizmo + meshes sent (before the ODE solve): median "
              f"{statistics.median(giz_ms):.2f} ms, p95 {_pct(giz_ms, 95):.2f} ms")
        _report("slider -> gizmo sent", sld_ms, sld_ref, 30.0)
        print(f"messages received by the client: {client.received}")
    finally:
        client.close()
        station.stop()
        server.stop()
        ctx.close()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
