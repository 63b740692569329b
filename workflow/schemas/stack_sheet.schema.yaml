$schema: "https://json-schema.org/draft/2020-12/schema"
description: a segmentation-stack cohort sheet (type stacks), one row per subject and phase; the cohort's labels name the numbers
type: object
properties:
  subject: {type: string, pattern: "^[A-Za-z0-9._-]+$"}
  phase: {type: string, enum: [ED, ES]}
  sax: {type: string, description: "SAX stack label map (NIfTI, slices along the 3rd voxel axis), relative to the sheet or absolute"}
  lax_2ch: {type: string, description: 2-chamber LAX segmentation of the same scan (optional)}
  lax_3ch: {type: string, description: 3-chamber LAX segmentation (optional)}
  lax_4ch: {type: string, description: 4-chamber LAX segmentation (optional)}
  split: {type: string, enum: [train, val, test]}
required: [subject, phase, sax]
