"""mjdrive.analysis: reading, plotting and explaining training runs, apart from the DQN.

``plots`` (figures of run folders, ``mjdrive-plot``; the figures in ``training_curves`` and
``track_maps``, what they share in ``plot_common``), ``crash_map`` and ``trace`` (where and how
runs crash), ``stats`` (aggregates over seeds), ``generalization`` (a policy on unseen starts
and held-out tracks), ``car_limits`` and ``lap_bound`` (what the car can do, the fastest
possible lap) and ``probe_summary`` (per-run lines for the notebook). Needs the ``train``
extra (matplotlib; torch for the tools that load a policy).
"""
