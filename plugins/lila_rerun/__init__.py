"""rerun recordings of sessions: the ``rerun`` display (``--ui rerun``) and ``lila view SESSION_DIR``."""
