"""The toolkit's lowest layer: the root error, frames and angles, motion sampling and file writing.

Every package (ik, env, planner, driver, tentacle, benchmarks) may import it; it imports none of
them. Import from the submodules (``core.errors``, ...); this file re-exports nothing.
"""
