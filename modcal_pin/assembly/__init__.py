"""Modular assemblies: the Assembly Incidence Matrix (:mod:`.aim`) read from YAML or JSON
(:mod:`.aim_files`), the module catalog (:mod:`.catalog`, templates in the top-level
``urdf_templates/``), the port-vector compiler (:mod:`.compiler`) and the URDF writer
(:mod:`.urdf_writer`); Timor module sets (:mod:`.timor_set`) and assemblies
(:mod:`.timor_files`, :mod:`.timor_assembly`) compiled as Timor composes them
(:mod:`.timor_compiler`)."""
