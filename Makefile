# Entry points of the project. Everything runs inside .venv + install/ (see scripts/).
.PHONY: setup test demo bench bench-realtime clean

setup:
	bash scripts/setup.sh

test: setup
	bash scripts/run_tests.sh

demo: setup
	bash scripts/run_demo.sh $(ARGS)

bench: setup
	bash scripts/run_bench.sh

# the real-time benchmark of issue 9 on its own, with the 10-minute soak (about 20 min; run it on a quiet machine)
bench-realtime: setup
	bash scripts/run_bench.sh bench/realtime_loop.py --soak-minutes 10 $(ARGS)

# removes the colcon output and caches; keeps .venv (rm -rf .venv for a full reset)
clean:
	rm -rf build install log .pytest_cache
	find src tests -name __pycache__ -type d -prune -exec rm -rf {} + 2>/dev/null || true
