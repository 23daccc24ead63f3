"""Bounded per-process caches, safe to share between threads.

The engine keeps plans, controller tables and robots it will be asked for again (a study asks for
the same ones chunk after chunk) in plain dicts of a fixed size. :func:`remember` stores an entry
and drops the oldest ones beyond the size. Threads may share a cache: a test runner's threads, a
user's thread pool, the driver's grading thread beside a study run in the same process.
``list(cache)`` and ``cache.pop(key, None)`` are each one step under the interpreter lock, where
``cache.pop(next(iter(cache)))`` could see another thread change the dict between its two steps.
Two threads may still build the same entry at once; both build the same value.
"""
from __future__ import annotations


def remember(cache: dict, key, value, limit: int):
    """``cache[key] = value`` after dropping the oldest entries, so that at most ``limit`` remain;
    returns ``value``."""
    if len(cache) >= limit:
        for old in list(cache)[: len(cache) - limit + 1]:
            cache.pop(old, None)
    cache[key] = value
    return value
