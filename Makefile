# The README's two commands: `make demo` and `make test`. Both set up everything first.
.PHONY: setup demo test lint bench

setup:
	bash scripts/setup.sh

demo: setup
	.venv/bin/softgrasp demo

test:
	bash scripts/test.sh

lint: setup
	.venv/bin/ruff check .
