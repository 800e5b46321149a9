# The README's two commands: `make demo` and `make test`. Both set up everything first.
.PHONY: setup demo test lint bench

setup:
	bash scripts/setup.sh

demo: setup
	.venv/bin/softgrasp demo

test:
	bash scripts/test.sh

bench:
	bash scripts/setup.sh --test
	for b in train capture propose sim api operator retrain dataset_io; do \
	  echo "== benchmarks/$$b.py"; .venv/bin/python benchmarks/$$b.py || exit 1; done

lint: setup
	.venv/bin/ruff check .
