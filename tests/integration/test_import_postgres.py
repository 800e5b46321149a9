"""Import into and export from PostgreSQL: a SQLite station's export merged into a shared
PostgreSQL database and exported again gives the same parquet file."""

from __future__ import annotations

import pytest

from app.dataset_io import export_dataset, import_dataset
from tests.integration.dataset_io_helpers import make_ctx, seed_station, table_counts
from tests.integration.pg_helpers import pg_server_fixture, pg_url_fixture  # noqa: F401

pytestmark = pytest.mark.postgres


def test_sqlite_export_round_trips_through_postgres(tmp_path, pg_url):
    src = make_ctx(tmp_path / "sqlite_station")
    pg = make_ctx(tmp_path / "pg_station", database_url=pg_url)
    try:
        assert pg.engine.dialect.name == "postgresql"
        seed_station(src, seed=7)
        seed_station(pg, seed=8, prefix="pg_")  # the shared database already has data
        export_dataset(src.engine, src.blobs, "hf", tmp_path / "from_sqlite")
        before = table_counts(pg)
        res = import_dataset(pg.engine, pg.blobs, tmp_path / "from_sqlite")
        assert res.pairs_added == 7 and res.captures_added == 4
        assert sorted(res.operators_added) == ["alice", "bob"]
        assert import_dataset(pg.engine, pg.blobs, tmp_path / "from_sqlite").pairs_added == 0
        assert table_counts(pg)["grasppair"] == before["grasppair"] + 7

        from app.dataset_io import make_filters

        export_dataset(pg.engine, pg.blobs, "hf", tmp_path / "from_pg",
                       make_filters(operators=["alice", "bob"]))
        name = "data/train-00000-of-00001.parquet"  # (the README names the filter used)
        assert (tmp_path / "from_sqlite" / name).read_bytes() == \
            (tmp_path / "from_pg" / name).read_bytes()
    finally:
        src.close()
        pg.close()
