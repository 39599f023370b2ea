"""The parts of :mod:`dytem_fast.store`, one job a module: ``layout`` (names, the plan),
``folders`` (what is ours), ``parts`` (content hash, schema, checks), ``manifest``,
``estimate``, ``merge`` (and repair), ``verify``."""
