"""Ground truth: simulated people and their camera. Never imported by the core (``model``,
``methods``, ``scene``, ``pipeline``): the method's assumptions must not grade themselves."""
