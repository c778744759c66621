// The STL extension's client: starts the stlc language server (`stlc lsp`, speaking LSP
// over stdio) for `.stl` files, with the executable and arguments from the settings
// `stlc.server.path` and `stlc.server.args`. Everything the editor shows beyond colours
// (diagnostics, hover, go to definition, completion, formatting, outline) comes from the
// server; this file only starts, restarts and stops it.
"use strict";

const vscode = require("vscode");
const { LanguageClient } = require("vscode-languageclient/node");

/** @type {LanguageClient | undefined} */
let client;

/** The command line of the server, from the settings. */
function serverCommand() {
  const config = vscode.workspace.getConfiguration("stlc");
  const command = config.get("server.path") || "stlc";
  const args = config.get("server.args") ?? ["lsp"];
  return { command, args };
}

async function start() {
  const { command, args } = serverCommand();
  // An executable without `transport` talks over its stdin and stdout.
  const serverOptions = { command, args };
  const clientOptions = {
    documentSelector: [
      { scheme: "file", language: "stl" },
      { scheme: "untitled", language: "stl" },
    ],
    // No `synchronize.fileEvents`: the server registers its own watcher for
    // `**/*.schema.toml` (a spec's signals come from the schema beside it), and a second
    // one here would send each change twice.
  };
  client = new LanguageClient("stlc", "STL language server", serverOptions, clientOptions);
  try {
    await client.start();
  } catch (error) {
    client = undefined;
    const shown = [command, ...args].join(" ");
    // `error` is whatever was thrown (`unknown`): an Error from a failed spawn, or anything
    const reason = error instanceof Error ? error.message : String(error);
    vscode.window.showErrorMessage(
      `Cannot start the STL language server \`${shown}\`: ${reason}. ` +
        "Install stlc with its `lsp` extra (pip install 'stlc[lsp]'), or set `stlc.server.path` " +
        "to the stlc inside your virtual environment."
    );
  }
}

async function stop() {
  const running = client;
  client = undefined;
  if (running) {
    await running.stop();
  }
}

async function restart() {
  await stop();
  await start();
}

/** @param {vscode.ExtensionContext} context */
async function activate(context) {
  context.subscriptions.push(
    vscode.commands.registerCommand("stlc.restartServer", restart),
    vscode.workspace.onDidChangeConfiguration((event) => {
      if (event.affectsConfiguration("stlc.server")) {
        restart();
      }
    })
  );
  await start();
}

function deactivate() {
  return stop();
}

module.exports = { activate, deactivate, serverCommand };
