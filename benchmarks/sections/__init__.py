"""The sections of the benchmark, one module each; `quadcosim.benchmarks.results.SECTIONS`
lists them in run order."""
