# Conda environment with the same dependencies as pyproject.toml.
# GPU users: replace the torch line with the CUDA build of your choice (see README, "GPU").
name: ndm
channels:
  - conda-forge
dependencies:
  - python=3.11
  - pip
  - numpy
  - scipy>=1.11
  - pandas>=2.0
  - scikit-image>=0.22
  - nibabel>=5.0
  - matplotlib>=3.7
  - pyvista>=0.43
  - jsonschema>=4.0
  - pyyaml>=6.0
  - pytest>=7.4
  - pytest-xdist>=3.5
  - pip:
      - torch==2.13.0
      - torchdiffeq>=0.2.3
      - snakemake>=9.17,<10   # 9.10-9.16 oversubscribe --cores (see pyproject.toml)
      - snakemake-executor-plugin-slurm>=2.0,<3
      - fpsample>=0.3
      - pycpd>=2.0
      - pot>=0.9
      - -e .
