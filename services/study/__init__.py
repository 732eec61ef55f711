"""The study: one training run (``freekick train``), the paper's whole study (``freekick reproduce``),
its analysis, figures and report, and the offline game used for golden digests and profiling."""
