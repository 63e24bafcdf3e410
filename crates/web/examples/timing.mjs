// Time of the playground's `simulate` in WebAssembly under node, for the default Double
// Bellows compare (60 s, DIDO and IEAR), against the native example (`cargo run --release -p
// airloop-web --example timing`). Needs the package: `cargo xtask web`, then
//   node crates/web/examples/timing.mjs [target/web/pkg]
import { readFileSync } from "node:fs";
import { join, resolve } from "node:path";
import { pathToFileURL } from "node:url";

const pkg = resolve(process.argv[2] ?? "target/web/pkg");
const mod = await import(pathToFileURL(join(pkg, "airloop_web.js")).href);
await mod.default({ module_or_path: readFileSync(join(pkg, "airloop_web_bg.wasm")) });

const systems = JSON.parse(mod.systems());
const db = JSON.parse(mod.system_toml(systems[0].name));
// Full rows (the API's default) and core rows (what the page asks for).
for (const [row, trace_hz] of ["full", "core"].flatMap((row) =>
  (process.env.HZ ?? "200,50").split(",").map((hz) => [row, Number(hz)]),
)) {
  const req = JSON.stringify({ toml: db.toml, label: db.label, trace_hz, row });
  let out;
  const n = 5;
  const t0 = performance.now();
  for (let i = 0; i < n; i++) out = mod.simulate(req);
  const ms = (performance.now() - t0) / n;
  const t1 = performance.now();
  const parsed = JSON.parse(out);
  const parse_ms = performance.now() - t1;
  const rows = parsed.runs.map((r) => `${r.mechanism} f=${r.row.frequency_hz} e=${r.row.energy_mwh_per_cycle}`);
  console.log(
    `wasm simulate (${parsed.runs.length} runs, ${row} rows, trace_hz ${trace_hz}): ${ms.toFixed(1)} ms, ` +
      `${out.length} bytes, JSON.parse ${parse_ms.toFixed(1)} ms; ${rows.join("; ")}`,
  );
}
