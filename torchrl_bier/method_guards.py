"""One class decorator for the buffers' mixins: methods that run the next class's method
inside a guard (:mod:`torchrl_bier.prefetch` drops the batches drawn ahead first,
:mod:`torchrl_bier.sharing` refuses outside the owner's process).

Examples:
    >>> import contextlib
    >>> from torchrl_bier.method_guards import guard_methods
    >>> class Base:
    ...     def save(self):
    ...         return "saved"
    >>> @contextlib.contextmanager
    ... def logged(self, name):
    ...     print("before", name)
    ...     yield
    >>> @guard_methods("save", guard=logged)
    ... class Mixin:
    ...     pass
    >>> class Buffer(Mixin, Base):
    ...     pass
    >>> Buffer().save()
    before save
    'saved'
"""

from __future__ import annotations

from collections.abc import Callable
from contextlib import AbstractContextManager
from typing import Any

__all__ = ["guard_methods"]


def guard_methods(
    *names: str, guard: Callable[[Any, str], AbstractContextManager]
) -> Callable[[type], type]:
    """Class decorator: each method of ``names`` runs the next class's method (in the
    instance's MRO) inside ``with guard(self, name):``.

    Args:
        *names: the methods to define on the decorated class.
        guard: ``guard(self, name)`` returns the context manager; it may raise to refuse
            the call.
    """

    def decorate(cls: type) -> type:
        for name in names:
            setattr(cls, name, _guarded(cls, name, guard))
        return cls

    return decorate


def _guarded(cls: type, name: str, guard) -> Callable:
    def method(self, *args, **kwargs):
        with guard(self, name):
            return getattr(super(cls, self), name)(*args, **kwargs)

    method.__name__ = name
    method.__qualname__ = f"{cls.__name__}.{name}"
    method.__doc__ = f"``{name}`` of the next class, inside ``{guard.__name__}``."
    return method
