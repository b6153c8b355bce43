"""Methods chained per body: live (:class:`LivePipeline`), offline (:func:`clean`)."""

from .live import BodyFrame, LivePipeline, clean, clean_many

__all__ = ["BodyFrame", "LivePipeline", "clean", "clean_many"]
