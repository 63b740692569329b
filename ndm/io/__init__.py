"""Reading and writing the project's files: label maps, meshes, sparse clouds, JSON; all writes atomic."""
