"""froxwarp benchmarks: scripts that time and measure quality and record results in benchmarks/results/."""
