"""mjdrive.analysis: reading, plotting and explaining training runs, apart from the DQN.

``plots`` (figures of run folders, ``mjdrive-plot``; the figures in ``training_curves`` and
``track_maps``, what they share in ``plot_common``), ``crash_map`` and ``trace`` (where and how
runs crash), ``stats`` (aggregates over seeds), ``generalization`` (a policy on unseen starts
and held-out tracks), ``car_limits`` and ``lap_bound`` (what the car can do, the fastest
possible lap), ``probe_summary`` (per-run lines for the notebook), ``procgen_tracks`` (the
figure of procedural tracks) and ``track_set_eval`` (a policy on a set of procedural tracks).
Needs the ``train`` extra (matplotlib; torch for the tools that load a policy).
"""
