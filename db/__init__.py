"""Persistence: SQLModel tables, engine + pragmas, migrations, blob store, queries."""
