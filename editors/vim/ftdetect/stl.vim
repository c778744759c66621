" *.stl is an stlc spec, unless it is an ASCII STL 3D model (which starts with `solid`).
" `set filetype`, not `setfiletype`: a spec starting with a `#` comment is taken for `conf` by
" the fallback detection, which runs first in Neovim.
autocmd BufRead,BufNewFile *.stl if getline(1) !~# '^\s*solid\>' | set filetype=stl | endif
