// Run the Khronos glTF validator (npm package gltf-validator) on one file and print its report
// as JSON. tests/test_gltf.py calls it with NODE_PATH set to the folder .ci/run installs it in:
//   NODE_PATH=~/.cache/motionviewer-ci/node_modules node scripts/validate_gltf.js walk.glb
const validator = require("gltf-validator");
const fs = require("fs");
const data = new Uint8Array(fs.readFileSync(process.argv[2]));
validator.validateBytes(data)
  .then((report) => console.log(JSON.stringify(report.issues)))
  .catch((error) => { console.error(String(error)); process.exit(1); });
