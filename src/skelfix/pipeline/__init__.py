"""Methods chained per body: live (:class:`LivePipeline`), offline (:func:`clean`)."""

from .live import BodyFrame, LivePipeline, clean, clean_many, learn_body

__all__ = ["BodyFrame", "LivePipeline", "clean", "clean_many", "learn_body"]
