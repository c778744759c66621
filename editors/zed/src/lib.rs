//! Starts the stlc language server for Zed: `stlc lsp` from the worktree's PATH, or the
//! command given in Zed's settings (`"lsp": {"stlc": {"binary": {"path": ..., "arguments":
//! [...]}}}`), e.g. the `stlc` of a virtual environment that is not on PATH.

use zed_extension_api::{self as zed, settings::LspSettings, LanguageServerId, Result};

struct StlcExtension;

impl zed::Extension for StlcExtension {
    fn new() -> Self {
        StlcExtension
    }

    fn language_server_command(
        &mut self,
        _language_server_id: &LanguageServerId,
        worktree: &zed::Worktree,
    ) -> Result<zed::Command> {
        let binary = LspSettings::for_worktree("stlc", worktree)
            .ok()
            .and_then(|settings| settings.binary);
        let args = binary
            .as_ref()
            .and_then(|b| b.arguments.clone())
            .unwrap_or_else(|| vec!["lsp".to_string()]);
        let command = match binary.and_then(|b| b.path) {
            Some(path) => path,
            None => worktree.which("stlc").ok_or_else(|| {
                "`stlc` is not on PATH: install it with `pip install 'stlc[lsp]'`, or set \
                 lsp.stlc.binary.path in Zed's settings"
                    .to_string()
            })?,
        };
        Ok(zed::Command { command, args, env: worktree.shell_env() })
    }
}

zed::register_extension!(StlcExtension);
