"""Layer 1: the spec file: dataclasses, parser, the restricted expression language, templates,
networks, tasks.
"""
