// Bundles the page's script (three.js included) into one file:
//     node build.mjs OUT_DIR
// Run by crates/gait-viewer/build.rs; nothing is fetched at run time.
import { build } from "esbuild";

const outdir = process.argv[2];
if (!outdir) {
  console.error("usage: node build.mjs OUT_DIR");
  process.exit(2);
}
await build({
  entryPoints: ["src/main.js"],
  bundle: true,
  minify: true,
  format: "esm",
  target: "es2020",
  outfile: `${outdir}/app.js`,
  logLevel: "warning",
  legalComments: "eof",
});
