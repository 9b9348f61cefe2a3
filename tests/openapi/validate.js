// Validates an OpenAPI document (a file path) against the OpenAPI 3.0 specification's schema and
// its rules, with swagger-parser. Exit 0 when valid; the reason on stderr and exit 1 when not.
const SwaggerParser = require("@apidevtools/swagger-parser");
const fs = require("fs");
const doc = JSON.parse(fs.readFileSync(process.argv[2], "utf8"));
SwaggerParser.validate(doc)
  .then(api => { console.log(`valid OpenAPI ${api.openapi}: ${Object.keys(api.paths).length} paths`); })
  .catch(err => { console.error(`invalid: ${err.message}`); process.exit(1); });
