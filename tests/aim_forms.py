"""An assembly written back in either AIM file form, for the loaders' round-trip tests."""

from modcal_pin.assembly.aim import Assembly


def assembly_mapping(assembly: Assembly, form: str) -> dict:
    """A plain mapping in the ``matrix`` or ``keyed`` file form of ``assembly`` (the matrix form
    keeps only the default names)."""
    a = assembly
    serials = any(a.module_serials) or any(a.joint_serials)
    if form == "matrix":
        out: dict = {
            "name": a.name,
            "links": list(a.module_types),
            "joints": list(a.joint_types),
            "aim": [[str(p) if p else 0 for p in row] for row in a.ports],
        }
        if serials:
            out.update(link_serials=list(a.module_serials), joint_serials=list(a.joint_serials))
        return out
    connections = []
    for j, (joint, kind) in enumerate(zip(a.joints, a.joint_types)):
        ports = {a.modules[i]: str(a.ports[i][j]) for i in range(len(a.modules)) if a.ports[i][j]}
        entry: dict = {"name": joint, "type": kind, "ports": ports}
        if a.joint_serials[j]:
            entry["serial"] = a.joint_serials[j]
        connections.append(entry)
    modules = {
        m: ({"type": t, "serial": s} if s else t)
        for m, t, s in zip(a.modules, a.module_types, a.module_serials)
    }
    return {"name": a.name, "modules": modules, "connections": connections}
