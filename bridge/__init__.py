"""handbridge: unlabeled optical hand markers in, labeled markers and hand poses out."""

__version__ = "0.1.0"
