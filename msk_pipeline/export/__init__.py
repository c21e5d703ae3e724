"""Exports of a run to other modelling tools (OpenSim: :mod:`.osim`, :mod:`.polyfit`, :mod:`.coordinates`)."""
