"""Results: a run's store scored (means, IQM and intervals, gaps), the paper's claims judged under the analysis plan,
sweeps over factors, and the report with its figures."""
