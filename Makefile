# Loops people repeat. Assumes the virtualenv from the README is active.
.PHONY: install test test-fast lint format smoke train
install:
	pip install -c constraints.txt -e ".[dev]"
test:
	pytest
test-fast:
	pytest -m "not slow"
lint:
	ruff check . && ruff format --check .
format:
	ruff format . && ruff check --fix .
smoke:
	python -m steerlab.train debug=smoke
train:
	python -m steerlab.train
