"""The scene stage: the scene file (XML, docs/scene-format.md) read into a host-side
`SceneDescription` (no Taichi here). `xml_tree` (XML with line numbers) -> `schema` (the
format as tables) -> `elements` (checked elements to description objects) -> `reader`
(load_scene); `units`, `geometry` (primitives and lattices), `presets` (the material library),
`description` (the dataclasses) and `defaults` (every default, one comment per key)."""


def __getattr__(name):   # taichi_sph.scene.load_scene (docs/scene-format.md)
    if name in ("load_scene", "load_scene_string"):
        from taichi_sph.scene import reader
        return getattr(reader, name)
    raise AttributeError(f"module 'taichi_sph.scene' has no attribute '{name}'")
