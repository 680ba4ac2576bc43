"""Statistics of episode records: per-episode metrics (:mod:`.metrics`), bootstrap CIs, summaries and verdicts
(:mod:`.statistics`), the oracle's gap rule (:mod:`.gap`) and paired differences against a reference
(:mod:`.paired`)."""
