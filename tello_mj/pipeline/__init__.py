"""The pipeline: the one flight loop and its policies (flight; the searching oracle: searching),
collection and datasets, closed-loop evaluation and reports, DAgger, videos, worker processes and
whole-file writes."""
