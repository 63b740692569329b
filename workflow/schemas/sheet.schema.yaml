$schema: "https://json-schema.org/draft/2020-12/schema"
description: a cohort sheet, one row per subject and phase
type: object
properties:
  subject: {type: string, pattern: "^[A-Za-z0-9._-]+$"}
  phase: {type: string, enum: [ED, ES]}
  mask: {type: string, description: path of the HR label map (NIfTI), relative to the sheet or absolute}
  split: {type: string, enum: [train, val, test]}
required: [subject, phase, mask]
