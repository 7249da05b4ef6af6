"""Sentence-transformers grounding: embeddings, nearest-exemplar retrieval, and the annotation filter."""
