"""What an evaluation runs: configurations (an agent, the scripted baseline or an oracle run's choice, each
building its own policy and env; :mod:`.configuration`) and the oracle's candidates (:mod:`.candidates`)."""
