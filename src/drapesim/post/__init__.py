"""Post-processing: statistics and plots of run results."""
