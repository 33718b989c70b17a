"""capbench harness: suites, jobs, results, scores, reports, leaderboards, traces."""
