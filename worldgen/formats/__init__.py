"""Encodings of chunks for clients: glTF binary meshes (:mod:`worldgen.formats.gltf`)."""
