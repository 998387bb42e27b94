// Bundles src/viewer.js with three.js into dist/viewer.js (one minified IIFE, no imports),
// which `limbs replay` inlines into a self-contained HTML file. Run `npm ci && npm run build`
// after changing src/; the bundle is committed so that `cargo build` never needs npm.
import { build } from "esbuild";
import { copyFileSync, readFileSync } from "node:fs";

await build({
  entryPoints: ["src/viewer.js"],
  bundle: true,
  format: "iife",
  minify: true,
  legalComments: "eof",
  target: ["es2020"],
  outfile: "dist/viewer.js",
  logLevel: "info",
});
copyFileSync("node_modules/three/LICENSE", "dist/THREE_LICENSE");
const three = JSON.parse(readFileSync("node_modules/three/package.json", "utf8"));
console.log(`bundled three ${three.version}`);
