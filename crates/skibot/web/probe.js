// What the browser tests (tools/browser) read of a page's 3D views: how many colours each view
// shows (every 97th pixel), read right after drawing it. Shared by the replay and live pages.
export function colours(scene, views) {
  return views.map(([r, c]) => {
    r.render(scene, c);
    const gl = r.getContext(), w = gl.drawingBufferWidth, h = gl.drawingBufferHeight;
    const px = new Uint8Array(w * h * 4);
    gl.readPixels(0, 0, w, h, gl.RGBA, gl.UNSIGNED_BYTE, px);
    const seen = new Set();
    for (let i = 0; i < px.length; i += 4 * 97) seen.add((px[i] << 16) | (px[i + 1] << 8) | px[i + 2]);
    return seen.size;
  });
}
