"""A Figure 2 block as its Python math and a C++ split of its outputs."""

from __future__ import annotations

from pydrake.systems.framework import Diagram, DiagramBuilder, LeafSystem
from pydrake.systems.primitives import Demultiplexer


def build_split(block: Diagram, math: LeafSystem, outputs) -> None:
    """Builds ``block`` of ``math``, a LeafSystem with one output port that
    holds every term, and a Demultiplexer (C++) that splits that port into
    ``outputs`` ((name, size) pairs, in order). ``math``'s input ports are
    exported under their own names, the split's outputs under ``outputs``'
    names.

    Where every consumer needs every output in every evaluation of the
    controller (psi's x and J, h; the feedback scales' s and a, B), one
    Python evaluation then serves them all, where a port each and a shared
    cache entry took three (docs/performance.md)."""
    builder = DiagramBuilder()
    builder.AddNamedSystem("terms", math)
    split = builder.AddNamedSystem("split", Demultiplexer([size for _, size in outputs]))
    builder.Connect(math.get_output_port(), split.get_input_port())
    for i in range(math.num_input_ports()):
        port = math.get_input_port(i)
        builder.ExportInput(port, port.get_name())
    for i, (name, _) in enumerate(outputs):
        builder.ExportOutput(split.get_output_port(i), name)
    builder.BuildInto(block)
