// After `vite build`: a gzip and a brotli copy beside every text asset of dist/ over 1 KiB, so the
// service sends them pre-compressed (handbench.api.static) instead of compressing per request.
import { readdirSync, readFileSync, statSync, writeFileSync } from "node:fs";
import { join } from "node:path";
import { brotliCompressSync, constants, gzipSync } from "node:zlib";

const root = new URL("../dist/", import.meta.url).pathname;
const TEXT = /\.(js|mjs|css|html|svg|json|map|txt)$/;

function* files(dir) {
  for (const name of readdirSync(dir)) {
    const p = join(dir, name);
    if (statSync(p).isDirectory()) yield* files(p);
    else if (TEXT.test(name)) yield p;
  }
}

let raw = 0;
let br = 0;
for (const p of files(root)) {
  const data = readFileSync(p);
  if (data.length < 1024) continue;
  const b = brotliCompressSync(data, { params: { [constants.BROTLI_PARAM_QUALITY]: 11, [constants.BROTLI_PARAM_SIZE_HINT]: data.length } });
  writeFileSync(p + ".br", b);
  writeFileSync(p + ".gz", gzipSync(data, { level: 9 }));
  raw += data.length;
  br += b.length;
}
console.log(`compressed dist/: ${(raw / 1e6).toFixed(2)} MB → ${(br / 1e6).toFixed(2)} MB brotli`);
