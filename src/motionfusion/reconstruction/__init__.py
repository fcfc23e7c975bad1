"""Full-body motion reconstruction from a few body-worn sensors (thesis §3.5, Tautges et al. 2011)."""
