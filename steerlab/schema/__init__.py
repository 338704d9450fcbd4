"""Typed option schemas: dataclasses whose annotations (``annotations``: ``Range``, ``Check``,
``TargetNode``, ``OpenNode``) say each option's type and range, checked by pydantic
(``validation``) into one line naming the key. The library's option classes are such
dataclasses, with their defaults (the one declaration of each option); ``steerlab.cli``'s
command schemas are made of them."""
