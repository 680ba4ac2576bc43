"""Work on the shipped agents and finished campaigns: ``impedance-gym demo`` (:mod:`.demo`), learning curves beside
the oracle (:mod:`.curves`) and the generated campaign sections of ``docs/results.md`` (:mod:`.report`)."""
