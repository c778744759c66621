// Driven by tests/test_editor_clients.py: tokenises texts with the VS Code extension's
// TextMate grammar through vscode-textmate and the real Oniguruma engine (vscode-oniguruma),
// as VS Code does. argv: the grammar's path. stdin: {"name": "text", ...}. stdout: {"name":
// [[[start, end, [scopes...]], ...] per line]} with UTF-16 offsets, as vscode-textmate gives.
"use strict";
const fs = require("fs");
const path = require("path");
const vsctm = require("vscode-textmate");
const oniguruma = require("vscode-oniguruma");

const grammarPath = process.argv[2];
const wasm = fs.readFileSync(path.join(path.dirname(require.resolve("vscode-oniguruma")), "onig.wasm"));
const onigLib = oniguruma
  .loadWASM(wasm.buffer.slice(wasm.byteOffset, wasm.byteOffset + wasm.byteLength))
  .then(() => ({
    createOnigScanner: (patterns) => new oniguruma.OnigScanner(patterns),
    createOnigString: (text) => new oniguruma.OnigString(text),
  }));
const registry = new vsctm.Registry({
  onigLib,
  loadGrammar: async (scopeName) =>
    scopeName === "source.stl"
      ? vsctm.parseRawGrammar(fs.readFileSync(grammarPath, "utf8"), grammarPath)
      : null,
});

(async () => {
  const texts = JSON.parse(fs.readFileSync(0, "utf8"));
  const grammar = await registry.loadGrammar("source.stl");
  const out = {};
  for (const [name, text] of Object.entries(texts)) {
    let stack = vsctm.INITIAL;
    out[name] = text.split("\n").map((line) => {
      const result = grammar.tokenizeLine(line, stack);
      stack = result.ruleStack;
      return result.tokens.map((t) => [t.startIndex, t.endIndex, t.scopes]);
    });
  }
  process.stdout.write(JSON.stringify(out));
})().catch((error) => {
  console.error(error);
  process.exit(1);
});
