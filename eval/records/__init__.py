"""Rollouts to records: configurations run over seeded episodes in processes, to records and a metrics table
(:mod:`.run`), to videos (:mod:`.video`); an eval's configurations with their grid searches (:mod:`.build`)."""
