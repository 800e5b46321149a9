"""``GET /api/v1/export`` (the dashboard's Export button): authenticated downloads of the
three formats through the real app."""

from __future__ import annotations

import csv
import io
import zipfile

import numpy as np
from fastapi.testclient import TestClient

from app.web import create_app
from tests.integration.dataset_io_helpers import db_truth, make_ctx, seed_station


def test_export_route_downloads_each_format(tmp_path):
    ctx = make_ctx(tmp_path / "station")
    seeded = seed_station(ctx, seed=6)
    truth = db_truth(ctx)
    headers = {"Authorization": f"Bearer {seeded['tokens']['bob']}"}
    try:
        with TestClient(create_app(ctx.settings, context=ctx)) as client:
            assert client.get("/api/v1/export").status_code == 401

            r = client.get("/api/v1/export", params={"format": "hf"}, headers=headers)
            assert r.status_code == 200 and r.headers["content-type"] == "application/zip"
            assert "attachment" in r.headers["content-disposition"]
            zf = zipfile.ZipFile(io.BytesIO(r.content))
            folder = tmp_path / "unzipped"
            zf.extractall(folder)
            (top,) = list(folder.iterdir())
            import datasets

            ds = datasets.load_dataset(str(top), split="train",
                                       cache_dir=str(tmp_path / "hf-cache"))
            assert sorted(ds["pair_uid"]) == sorted(truth)

            r = client.get("/api/v1/export", headers=headers,
                           params={"format": "csv", "category": ["cylindrical", "spherical"]})
            assert r.status_code == 200 and r.headers["content-type"].startswith("text/csv")
            rows = list(csv.DictReader(io.StringIO(r.text)))
            assert sorted(row["pair_uid"] for row in rows) == sorted(
                uid for uid, t in truth.items()
                if t["object"].category in ("cylindrical", "spherical"))

            r = client.get("/api/v1/export", headers=headers, params={"format": "npz"})
            assert r.status_code == 200
            with np.load(io.BytesIO(r.content)) as z:
                assert z["rigid"].shape == (len(truth), 7)

            r = client.get("/api/v1/export", headers=headers, params={"category": "squishy"})
            assert r.status_code == 422 and r.json()["field"] == "category"
            r = client.get("/api/v1/export", headers=headers,
                           params={"format": "npz", "object": "no_such_object"})
            assert r.status_code == 422 and "no pairs match" in r.json()["detail"]
    finally:
        ctx.close()
